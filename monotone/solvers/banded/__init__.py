"""monotone.solvers.banded: the O(N) banded engine — the inclusion H y + λ W B(y) ∋ b with banded SPD H
and separable B by semismooth Newton (``inclusion``: :class:`BandedInclusion`), its local passes
(``local``: the window pass, chain windows, the restricted inclusion), the symmetric banded matrices
it works on (``matrices``), the laws' piecewise-linear tables (``tables``), its compiled passes
(``kernels``, numba, imported when first used), the exact chain method (``chain``), and the
resolvent of two-block skew D + separable B by elimination onto it (``twoblock``: :class:`BandedResolvent`)."""
from __future__ import annotations

from .inclusion import BandedInclusion, LOCAL_WINDOW_CAP
from .local import law_hooks
from .matrices import MAX_BANDWIDTH, green_halfwidth
from .twoblock import BandedResolvent, TwoBlockElimination, banded_resolvent

__all__ = ["BandedInclusion", "LOCAL_WINDOW_CAP", "law_hooks", "MAX_BANDWIDTH", "green_halfwidth",
           "BandedResolvent", "TwoBlockElimination", "banded_resolvent"]
