"""Building the FMUs: `flexlink build` and everything that needs an FMU built.

- python_fmu: the pythonfmu FMUs (FMI 2.0 co-simulation), from slave.py.in and the runtime;
- native: the native C FMUs (FMI 2.0 and FMI 3.0, each Model Exchange and co-simulation),
  from native/ and the generated interface files;
- toolchain: the C compilers of every platform;
- model_description: the modelDescription.xml of every FMU, from the model's interface.
"""
from __future__ import annotations

from collections.abc import Callable
from functools import partial
from pathlib import Path

from ..catalog import MODELS
from .native import build_native_fmu, build_native_fmu_fmi3, native_identifier
from .python_fmu import build_python_fmu


def fmu_builders(out_dir: Path) -> dict[str, Callable[[], Path]]:
    """FMU name -> a function that builds that FMU into out_dir: the pythonfmu variant of
    every model into out_dir/python/ (FMI 2.0 CS), the native one into out_dir/native/
    (FMI 2.0 ME and CS), and the native FMI 3.0 one (ME and CS) into out_dir/fmi3/, named
    fmi3/<model identifier>."""
    out_dir = Path(out_dir)
    builders = {m: partial(build_python_fmu, m, out_dir / "python") for m in MODELS}
    builders |= {native_identifier(m): partial(build_native_fmu, m, out_dir / "native") for m in MODELS}
    builders |= {f"fmi3/{native_identifier(m)}": partial(build_native_fmu_fmi3, m, out_dir / "fmi3")
                 for m in MODELS}
    return builders


def build_all(out_dir: Path, identifiers: list[str] | None = None) -> list[Path]:
    """The named FMUs (all nine by default); an unknown name raises UnknownModel first."""
    builders = fmu_builders(out_dir)
    unknown = [name for name in identifiers or [] if name not in builders]
    if unknown:
        raise UnknownModel(f"unknown model {unknown[0]!r}; valid: {', '.join(builders)}")
    return [builders[name]() for name in identifiers or builders]


class UnknownModel(ValueError):
    """A model identifier that is not one of the FMUs this project builds."""
