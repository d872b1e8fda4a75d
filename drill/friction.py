"""The public path ``drill.friction`` is the module :mod:`drill.model.friction` itself:
``import drill.friction``, ``from drill.friction import ...`` and the attribute ``drill.friction``
all give that one module object."""
import sys

from drill.model import friction as _home

sys.modules[__name__] = _home
