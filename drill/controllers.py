"""The public path ``drill.controllers`` is the module :mod:`drill.control.controllers` itself:
``import drill.controllers``, ``from drill.controllers import ...`` and the attribute ``drill.controllers``
all give that one module object."""
import sys

from drill.control import controllers as _home

sys.modules[__name__] = _home
