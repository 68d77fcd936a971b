"""Motorlab: declarative, cached experiment pipelines for learning-based sensorimotor control.

One import namespace for the repository's top-level folders: ``motorlab.pipeline``,
``motorlab.stages``, ``motorlab.plants``, ``motorlab.learners``, ``motorlab.controllers`` and
``motorlab.tasks`` are the folders ``pipeline/``, ``stages/``, … of the checkout.

How the folders become one namespace: a wheel installs them inside this package
(``site-packages/motorlab/pipeline/…``, setuptools ``package-dir`` mapping in
``pyproject.toml``); in a checkout — an editable install, ``PYTHONPATH=<checkout>`` or a copy of
the tree — they sit beside this folder, and the one line below adds the checkout to this
package's ``__path__`` (the ``pkgutil`` idiom for a package spread over several directories).
"""
from __future__ import annotations

from pathlib import Path

_HERE = Path(__file__).resolve().parent
if not (_HERE / "pipeline").is_dir():          # a checkout: the subpackages are our siblings
    __path__.append(str(_HERE.parent))          # type: ignore[name-defined]


def package_root() -> Path:
    """The directory that holds Motorlab's subpackages (``plants/``, ``conf/`` in a checkout):
    the checkout itself, or ``site-packages/motorlab`` for a wheel. Relative model paths
    (``plants/finger/scene.xml``) and task files are resolved against it."""
    return _HERE if (_HERE / "pipeline").is_dir() else _HERE.parent


def __getattr__(name: str):  # the version, read lazily from the installed metadata
    if name == "__version__":
        from importlib.metadata import PackageNotFoundError, version

        try:
            return version("motorlab")
        except PackageNotFoundError:
            return "0+unknown"
    raise AttributeError(name)
