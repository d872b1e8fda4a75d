"""The public path ``drill.friction``: the module lives in :mod:`drill.model.friction`."""
from drill.model.friction import *  # noqa: F401,F403
from drill.model.friction import __all__  # noqa: F401
