"""The public path ``drill.controllers``: the module lives in :mod:`drill.control.controllers`."""
from drill.control.controllers import *  # noqa: F401,F403
from drill.control.controllers import __all__  # noqa: F401
