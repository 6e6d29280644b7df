"""Where the Drake models live and how to resolve ``package://drake_eddy_models/...`` offline; where the
project's own files (diagrams/, hardware/) are found from any working directory.

models/ (repository root) holds package.xml (package ``drake_eddy_models``) and the SDF, OBJ, MTL and
PNG files; nothing there refers to another package or a remote resource. Imports no pydrake at load.
"""

from pathlib import Path

PACKAGE_NAME = "drake_eddy_models"
_PROJECT_ROOT = Path(__file__).resolve().parent.parent


def project_file(filename):
    """``filename`` (a pathlib.Path) as given if it exists from the working directory, else, for a
    relative path, the project's own file of that name if there is one (e.g. "diagrams/square.yaml",
    the commands' default, run from another folder), else as given (reading it then fails naming it)."""
    path = Path(filename)
    if not path.exists() and not path.is_absolute() and (_PROJECT_ROOT / path).is_file():
        return _PROJECT_ROOT / path
    return path


def models_dir():
    """Absolute path (pathlib.Path) of the models/ directory that holds package.xml."""
    return _PROJECT_ROOT / "models"


def add_package(parser_or_package_map):
    """Registers ``drake_eddy_models`` (models_dir()) in a pydrake ``Parser``'s package map or in a
    ``PackageMap``, so ``package://drake_eddy_models/raft.sdf`` resolves. Returns the PackageMap.

    Calling it again on the same map is a no-op; raises ValueError if the map already has the package
    name at a different path."""
    package_map = getattr(parser_or_package_map, "package_map", None)
    package_map = package_map() if callable(package_map) else parser_or_package_map
    path = models_dir()
    if package_map.Contains(PACKAGE_NAME):
        registered = Path(package_map.GetPath(PACKAGE_NAME)).resolve()
        if registered != path:
            raise ValueError(f"package {PACKAGE_NAME!r} is already registered at {registered}, not {path}")
    else:
        package_map.AddPackageXml(str(path / "package.xml"))
    return package_map
