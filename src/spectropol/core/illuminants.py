"""CIE illuminant spectra: the one lookup that the renderer and the colour recipe share."""

from __future__ import annotations

import numpy as np

from .constants import WAVELENGTHS_NM
from .errors import InputError


def illuminant_spd(
    name: str,
    wavelengths: np.ndarray = WAVELENGTHS_NM,
    normalise_nm: float | None = None,
) -> np.ndarray:
    """Relative spectral power of a CIE illuminant at the given wavelengths.

    Parameters
    ----------
    name : str
        A key of colour-science's ``SDS_ILLUMINANTS`` (``A``, ``D65``, ``FL2``, ...).
    wavelengths : numpy.ndarray
        Wavelengths in nm (default: the 36 reconstruction bands, 380-730 nm).
    normalise_nm : float, optional
        Scale so that the spectrum is 1 at this wavelength (nm); None keeps the table's scale.

    Returns
    -------
    numpy.ndarray
        float64, one value per wavelength, linearly interpolated in the tabulated spectrum
        (on the table's own grid: its values exactly).

    Raises
    ------
    InputError
        ``name`` is not a known illuminant.

    Examples
    --------
    >>> spd = illuminant_spd("D65", normalise_nm=560.0)
    >>> spd.shape, float(spd[WAVELENGTHS_NM.tolist().index(560)])
    ((36,), 1.0)
    """
    import colour  # lazy: raw and published runs never load colour-science at parse time

    if name not in colour.SDS_ILLUMINANTS:
        raise InputError(
            f"unknown illuminant {name!r}",
            fix="use a key of colour.SDS_ILLUMINANTS (config products.illuminant lists them)",
        )
    sd = colour.SDS_ILLUMINANTS[name]
    spd = np.interp(np.asarray(wavelengths, dtype=np.float64), sd.wavelengths, sd.values)
    if normalise_nm is not None:
        spd = spd / np.interp(float(normalise_nm), sd.wavelengths, sd.values)
    return spd
