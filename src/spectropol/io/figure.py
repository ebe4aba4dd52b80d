"""Matplotlib figures drawn off-screen without pyplot, so the user's backend is never changed.

Every figure-writing function of spectropol makes its figure with :func:`subplots` or
:func:`figure` (a
:class:`matplotlib.figure.Figure` on its own Agg canvas) instead of ``matplotlib.pyplot``:
nothing calls ``matplotlib.use`` and nothing is registered with pyplot (no ``plt.close``).
matplotlib is imported only when a figure is made.
"""

from __future__ import annotations

from typing import Any


def figure(
    figsize: tuple[float, float] | None = None,
    dpi: float | None = None,
    constrained_layout: bool = False,
) -> Any:
    """A new off-screen :class:`matplotlib.figure.Figure` on its own Agg canvas (no axes).

    Parameters
    ----------
    figsize
        Figure size (inches); matplotlib's default when None.
    dpi
        Resolution (dots per inch); matplotlib's default when None.
    constrained_layout
        Use matplotlib's constrained layout engine.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (``fig.savefig`` or ``fig.canvas.draw()`` then ``buffer_rgba()``).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, dpi=dpi, layout="constrained" if constrained_layout else None)
    FigureCanvasAgg(fig)
    return fig


def subplots(
    nrows: int = 1,
    ncols: int = 1,
    *,
    figsize: tuple[float, float] | None = None,
    dpi: float | None = None,
    constrained_layout: bool = False,
    **kwargs: Any,
) -> tuple[Any, Any]:
    """A new off-screen figure and its axes, like ``matplotlib.pyplot.subplots``.

    Parameters
    ----------
    nrows, ncols
        Grid of axes.
    figsize
        Figure size (inches); matplotlib's default when None.
    dpi
        Resolution (dots per inch); matplotlib's default when None.
    constrained_layout
        Use matplotlib's constrained layout engine.
    **kwargs
        Passed to :meth:`matplotlib.figure.Figure.subplots` (``sharex``, ``sharey``, ``squeeze``,
        ``subplot_kw``, ``gridspec_kw``).

    Returns
    -------
    tuple
        ``(figure, axes)``; the figure has an Agg canvas (``fig.canvas.buffer_rgba()`` after
        ``fig.canvas.draw()``, or ``fig.savefig``).
    """
    fig = figure(figsize, dpi, constrained_layout)
    return fig, fig.subplots(nrows, ncols, **kwargs)
