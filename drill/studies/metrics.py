"""The public path ``drill.studies.metrics`` is the module :mod:`drill.metrics` itself (the
stick-slip metrics sit below the results and the studies, which both use them): ``import
drill.studies.metrics`` and ``from drill.studies.metrics import ...`` give that one module object."""
import sys

import drill.metrics

sys.modules[__name__] = sys.modules["drill.metrics"]
