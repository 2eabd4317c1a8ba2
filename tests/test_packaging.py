"""The installed distribution: one top-level name, ``sagabot``, that works outside the checkout;
and the layers (cli -> gym -> evolution -> hal -> model -> files) import nothing above their
own."""

import ast
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
#: The repository's folders that make the package, and where each lands in it.
PACKAGE_DIRS = {
    "scripts": "sagabot",
    "files": "sagabot.files",
    "model": "sagabot.model",
    "hal": "sagabot.hal",
    "evolution": "sagabot.evolution",
    "gym": "sagabot.gym",
}
#: What each layer may import of sagabot (besides its own modules and the package root).
ALLOWED = {
    "sagabot.files": (),
    "sagabot.model": ("sagabot.files",),
    "sagabot.hal": ("sagabot.files", "sagabot.model"),
    "sagabot.evolution": ("sagabot.files", "sagabot.model", "sagabot.hal"),
    "sagabot.gym": ("sagabot.files", "sagabot.model", "sagabot.hal", "sagabot.evolution"),
}


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """A non-editable install of a copy of the sources into a folder of its own."""
    tmp = tmp_path_factory.mktemp("install")
    source = tmp / "source"
    source.mkdir()
    for name in (*PACKAGE_DIRS, "pyproject.toml", "README.md"):
        copy = shutil.copytree if (ROOT / name).is_dir() else shutil.copy
        copy(
            ROOT / name,
            source / name,
            **({"ignore": shutil.ignore_patterns("__pycache__")} if (ROOT / name).is_dir() else {}),
        )
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check", "-q"]
    build = [*pip, "wheel", "--no-deps", "--no-build-isolation", "-w", str(tmp / "dist")]
    subprocess.run([*build, str(source)], check=True, cwd=tmp, timeout=300)
    (wheel,) = (tmp / "dist").glob("sagabot-*.whl")
    site = tmp / "site"
    install = [*pip, "install", "--no-deps", "--no-index", "--target", str(site), str(wheel)]
    subprocess.run(install, check=True, cwd=tmp, timeout=300)
    return wheel, site


def test_the_wheel_holds_sagabot_and_nothing_else_at_the_top_level(installed):
    wheel, site = installed
    with zipfile.ZipFile(wheel) as archive:
        top = {name.split("/")[0] for name in archive.namelist()}
    assert {t for t in top if not t.endswith(".dist-info")} == {"sagabot"}
    packages = {p.name for p in site.iterdir() if p.is_dir() and not p.name.endswith("-info")}
    assert packages - {"bin"} == {"sagabot"}
    # Every package of the checkout (each folder with an __init__.py) is in the wheel.
    for folder, package in PACKAGE_DIRS.items():
        for init in (ROOT / folder).rglob("__init__.py"):
            sub = init.parent.relative_to(ROOT / folder)
            installed_init = site / Path(*package.split(".")) / sub / "__init__.py"
            assert installed_init.is_file(), f"{package}.{'.'.join(sub.parts)} is not installed"


def test_the_installed_command_runs_outside_the_checkout(installed, tmp_path):
    _, site = installed
    env = {**os.environ, "PYTHONPATH": str(site)}
    run = {"cwd": tmp_path, "env": env, "capture_output": True, "text": True, "timeout": 120}
    probe = "import sagabot.cli, sagabot.evolution.trial as t; print(t.__file__)"
    where = subprocess.run([sys.executable, "-c", probe], check=True, **run)
    assert Path(where.stdout.strip()).is_relative_to(site), where.stdout
    command = subprocess.run([str(site / "bin" / "sagabot"), "--help"], **run)
    assert command.returncode == 0, command.stderr
    assert "evolve" in command.stdout and "transfer" in command.stdout


def _imports(path: Path, package: str) -> set[str]:
    """The sagabot modules that module ``path`` (in ``package``) imports, absolute names."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.rsplit(".", node.level - 1)[0] if node.level > 1 else package
                found.add(f"{base}.{node.module}" if node.module else base)
            elif node.module:
                found.add(node.module)
    return {name for name in found if name.split(".")[0] == "sagabot"}


@pytest.mark.parametrize("layer", list(ALLOWED))
def test_no_layer_imports_one_above_it(layer):
    folder = ROOT / next(d for d, name in PACKAGE_DIRS.items() if name == layer)
    allowed = (layer, *ALLOWED[layer])
    upward = []
    for path in sorted(folder.rglob("*.py")):
        relative = path.relative_to(folder).with_suffix("")
        package = ".".join([layer, *relative.parts[:-1]])
        for name in _imports(path, package):
            if name != "sagabot" and not any(
                name == a or name.startswith(a + ".") for a in allowed
            ):
                upward.append(f"{path.relative_to(ROOT)} imports {name}")
    assert not upward, "\n".join(upward)
