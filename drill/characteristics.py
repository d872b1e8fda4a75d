"""The public path ``drill.characteristics``: the module lives in :mod:`drill.numerics.characteristics`."""
from drill.numerics.characteristics import *  # noqa: F401,F403
from drill.numerics.characteristics import __all__  # noqa: F401
