"""How wrong is a heuristic, and which algorithm will still learn with it? (docs/assess.md)

``heurl.assess(study, out=None)`` is the API's function, and ``heurl.assess`` is also this package:
once a submodule is imported Python binds the package to that name on ``heurl``, so the package itself
is made callable, and ``heurl.assess(...)`` means the same whichever was imported first.
"""

import sys
import types

from heurl.assess.assess import assess


class _CallablePackage(types.ModuleType):
    def __call__(self, study, out=None):
        return assess(study, out)


sys.modules[__name__].__class__ = _CallablePackage

__all__ = ["assess"]
