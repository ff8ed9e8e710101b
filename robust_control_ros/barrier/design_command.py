"""``robust-control design barrier``: the design procedure for a user's parameters, as files and plots."""
import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

from robust_control_ros.barrier.design import run_design, save_design
from robust_control_ros.barrier.params import default_barrier_params, load_barrier_params

__all__ = ['plot_design_reference', 'gains_table', 'run_design_command']


def plot_design_reference(design, path):
    """The planned opening: bar angle, motor speed r = ω_m*, current i_a*, feed-forward u* (paper Fig. 8 style)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    ref, p = design.reference, design.params
    fig, axes = plt.subplots(4, 1, figsize=(7.0, 8.0), dpi=110, sharex=True)
    axes[0].plot(ref.t, np.degrees(ref.theta_m * p.N_g))
    axes[0].axhline(np.degrees(p.theta_f), color='0.5', ls='--', lw=0.8, label='open stop')
    axes[0].set_ylabel('bar angle θ* [deg]')
    axes[0].legend(fontsize=8)
    axes[1].plot(ref.t, ref.omega_m)
    axes[1].set_ylabel('r = ω_m* [rad/s]')
    axes[2].plot(ref.t, design.i_a)
    axes[2].axhline(0.5 * p.i_aM, color='r', ls=':', lw=0.8, label='0.5 i_aM')
    axes[2].axhline(0.05 * p.i_aM, color='r', ls=':', lw=0.8, label='0.05 i_aM (soft)')
    axes[2].set_ylabel('i_a* [A]')
    axes[2].legend(fontsize=8)
    axes[3].plot(ref.t, ref.u_ff)
    axes[3].set_ylabel('u_ff = u* [V]')
    axes[3].set_xlabel('t [s]')
    for ax in axes:
        ax.grid(True, alpha=0.3)
    stats = design.ocp
    fig.suptitle(f'OCP reference ({"θ ≤ θ_f" if stats["theta_ub"] else "paper variant"}): {stats["status"]}, '
                 f'{stats["iterations"]} it, {stats["solve_time_s"]:.2f} s', fontsize=9)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def gains_table(design):
    """Fixed-width table of the design points."""
    lines = [f'{"alpha":>6} {"theta":>8} {"k_p [V/rad]":>12} {"k_d [V s/rad]":>14} {"gamma*":>8} '
             f'{"Hinf":>7}  poles', '-' * 78]
    for g in design.gains:
        poles = ', '.join(f'{re:.2f}{im:+.2f}j' for re, im in g['poles'])
        lines.append(f'{g["alpha_decay"]:6.1f} {g["theta_sector"]:8.4f} {g["k_p"]:12.4f} {g["k_d"]:14.4f} '
                     f'{g["gamma"]:8.3f} {g["hinf_norm"]:7.2f}  {poles}')
    return '\n'.join(lines)


def run_design_command(params_file, out_dir, *, paper_variant=False, tradeoff=True, current_floor=None):
    """Design for the parameters in ``params_file`` (default: the nominal set) into ``out_dir``.

    ``current_floor`` replaces the plan's soft current floor (fraction of i_aM, 0.05 in (26)).
    The paper's 0.05 leaves the controller 1 A of braking authority in the coasting phase, and the
    unidirectional driver has no other: a bar that decelerates less than planned (heavier, less
    friction, tail wind) then reaches the stop too fast.  0.075 keeps 1.5 A in reserve; see
    docs/evaluation.md, "A braking margin in the plan".
    """
    from robust_control_ros.barrier import lmi, ocp

    params = load_barrier_params(params_file) if params_file else default_barrier_params()
    settings = ocp.default_ocp_settings()
    if paper_variant:
        settings = dataclasses.replace(settings, theta_ub=False)
    if current_floor is not None:
        settings = dataclasses.replace(settings, current_floor_fraction=current_floor)
    out_dir = Path(out_dir)
    started = time.monotonic()
    design = run_design(params, ocp_settings=settings, log=lambda text: print(f'[design] {text}', file=sys.stderr))
    save_design(design, out_dir)
    written = [plot_design_reference(design, out_dir / 'reference.png')]
    if tradeoff:
        t0 = time.monotonic()
        curves = lmi.tradeoff_curves(params)
        written.append(lmi.plot_tradeoff(curves, out_dir / 'tradeoff.png'))
        print(f'[design] trade-off curves in {time.monotonic() - t0:.1f} s', file=sys.stderr)
    print(f'\ndesign for parameters {design.params_hash[:23]}... written to {out_dir.resolve()}')
    print(f'  design.json, reference.csv, {", ".join(p.name for p in written)}')
    print(f'  OCP: {design.ocp["status"]}, cost {design.ocp["cost"]:.5g}, {design.ocp["iterations"]} iterations, '
          f'solve {design.ocp["solve_time_s"]:.2f} s\n')
    print(gains_table(design))
    print(f'\ntotal {time.monotonic() - started:.1f} s')
    return 0
