"""The public path ``drill.characteristics`` is the module :mod:`drill.numerics.characteristics` itself:
``import drill.characteristics``, ``from drill.characteristics import ...`` and the attribute ``drill.characteristics``
all give that one module object."""
import sys

from drill.numerics import characteristics as _home

sys.modules[__name__] = _home
