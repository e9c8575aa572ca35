"""Says what is wrong when a folder named pbrtool shadows the package: Python puts a script's
folder first on its path, and a folder there without an __init__.py becomes a namespace package
named pbrtool, with no __version__, before the installed one is found."""

import pbrtool as _package

if not hasattr(_package, "__version__"):
    raise ImportError(f"a folder named pbrtool ({', '.join(map(str, _package.__path__))}) shadows the pbrtool package "
                      "(Python puts a script's folder first on its path); rename that folder, or run the script "
                      "from another one")
