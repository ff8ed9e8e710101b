"""Writing a run's figures: one place for the title, layout, file and bookkeeping of every PNG."""
from pathlib import Path

__all__ = ['FigureWriter']


class FigureWriter:
    """Saves figures into ``out_dir`` (created) with a common ``title``; :attr:`written` lists the paths."""

    def __init__(self, out_dir, title=''):
        self.out_dir = Path(out_dir)
        self.out_dir.mkdir(parents=True, exist_ok=True)
        self.title = title
        self.written = []

    def __call__(self, fig, name):
        """Title, tight layout, ``out_dir/name``, close the figure (matplotlib's pyplot state is freed)."""
        import matplotlib.pyplot as plt
        if self.title:
            fig.suptitle(self.title, fontsize=9)
        fig.tight_layout()
        path = self.out_dir / name
        fig.savefig(path)
        plt.close(fig)
        self.written.append(path)
        return path
