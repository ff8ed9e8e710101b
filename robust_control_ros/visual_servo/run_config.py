"""What one closed-loop visual-servo run needs, as :func:`robust_control_ros.visual_servo.simulate.simulate` and the
nodes take it; :func:`robust_control_ros.visual_servo.scenarios.run_config` builds it from a scenario case."""
from dataclasses import dataclass

import numpy as np

__all__ = ['LOST_POLICIES', 'RunConfig']

#: What a frame without both markers does (:mod:`robust_control_ros.visual_servo.simulate`).
LOST_POLICIES = ('hold', 'safe')


@dataclass(frozen=True)
class RunConfig:
    """Everything one closed-loop run needs (built from a scenario case by
    :func:`robust_control_ros.visual_servo.scenarios.run_config`).

    Attributes
    ----------
    duration : float
        s.
    frame_rate : float
        Camera/controller rate, frames/s (continuous runs: the output grid).
    n_sub : int
        RK4 sub-steps per frame.
    time : {'discrete', 'continuous'}
    q0 : numpy.ndarray
        Initial joint angles, rad (q̇(0) = 0); also the known seed of the reconstruction.
    reference : StepReference or HarmonicReference
    arm : ArmParams
        The true plant.
    geometry : ArmGeometry
        The nominal geometry the reconstruction (and the affine calibration) assumes.
    camera : CameraParams
        The camera model the reconstruction assumes (θ = 0).
    plant_camera : CameraParams
        The real camera (rolled in S11).
    markers : MarkerParams
    gains : ControllerGains
    mode : {'ideal', 'exact', 'affine'}
    quant, noise : float
        px; ``seed`` of the noise.
    delay : int
        Frames.
    image : bool
        Measure through render → track.
    on_lost : {'hold', 'safe'}
        What a frame without both markers does (see the module docstring).
    use_elbow : bool
        On such a frame, solve φ1, φ2 from the elbow marker alone when it is seen (exact mode).
    name : str
        ``scenario/case`` for messages.
    plant_geometry : ArmGeometry or None
        The true arm's geometry (link length errors, ``plant.link_scale_l2``/``l3``): where the markers are;
        None means :attr:`geometry`. Read it through :attr:`true_geometry`.
    """

    duration: float
    frame_rate: float
    n_sub: int
    time: str
    q0: np.ndarray
    reference: object
    arm: object
    geometry: object
    camera: object
    plant_camera: object
    markers: object
    gains: object
    mode: str = 'ideal'
    quant: float = 0.0
    noise: float = 0.0
    seed: int = 0
    delay: int = 0
    image: bool = False
    on_lost: str = 'hold'
    use_elbow: bool = True
    name: str = ''
    plant_geometry: object = None

    @property
    def true_geometry(self):
        """The geometry of the true arm: :attr:`plant_geometry`, or :attr:`geometry` when it is None."""
        return self.geometry if self.plant_geometry is None else self.plant_geometry

    @property
    def Ts(self):
        """Frame period, s."""
        return 1.0 / self.frame_rate

    @property
    def frames(self):
        """Number of frames k = 0 … N−1 with t_k < duration."""
        return int(round(self.duration * self.frame_rate))

    def windows(self):
        """Constant-set-point windows (W1, W2 of S1) or the T1 transient/steady split, s."""
        return self.reference.windows(self.duration)
