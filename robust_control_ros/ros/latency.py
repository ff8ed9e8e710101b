"""Rolling statistics of a message latency, for ``/diagnostics`` and the benchmark."""
import numpy as np

__all__ = ['LatencyWindow']


class LatencyWindow:
    """The last ``window`` latency samples and their median, p99 and maximum.

    Parameters
    ----------
    window : int
        Number of most recent samples kept (default 1000: 10 s at 100 Hz).
    """

    def __init__(self, window=1000):
        self._samples = np.zeros(int(window))
        self._n = 0
        self._i = 0
        self.count = 0

    def add(self, latency_ns):
        """Add one latency sample, in ns."""
        self._samples[self._i] = latency_ns * 1e-3
        self._i = (self._i + 1) % len(self._samples)
        self._n = min(self._n + 1, len(self._samples))
        self.count += 1

    def snapshot(self, prefix):
        """``{prefix_p50_us, prefix_p99_us, prefix_max_us}`` over the window (empty before any sample)."""
        if self._n == 0:
            return {}
        values = self._samples[:self._n]
        return {f'{prefix}_p50_us': float(np.percentile(values, 50)),
                f'{prefix}_p99_us': float(np.percentile(values, 99)),
                f'{prefix}_max_us': float(values.max())}
