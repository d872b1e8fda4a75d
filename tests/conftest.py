"""Hypothesis profiles (issue 18: no default-suite outcome may depend on chance).

The default profile "ci" derandomises hypothesis: every run of the suite tries the same examples
(those the tests' strategies and ``@example``s give), so a landing cannot fail because one run
drew an unlucky input.  Exploring for new counterexamples is a deliberate act:
``HYPOTHESIS_PROFILE=explore python -m pytest`` draws fresh random examples (10x as many);
what it finds becomes an ``@example`` and, where it shows a wrong bound, a corrected assertion.
"""
import os

from hypothesis import settings

settings.register_profile("ci", derandomize=True, print_blob=True)
settings.register_profile("explore", derandomize=False, max_examples=400, print_blob=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))
