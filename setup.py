"""The wheel's build step beyond pyproject.toml: the firmware that `make` built goes into the wheel.

The simulator loads the units' host builds (build/host/lib*.so, `make host-libs`) and, for
`--firmware avr`, the simavr harness and the AVR images (build/hil/libhexwire_avr.so and
build/firmware/*.elf, `make hil-lib`). They are looked up in build/ beside the package folders
(hexwire.sim.firmware.host_lib_dir, hexwire.sim.avr), which is the repository's build/ in a checkout
or an editable install. A wheel built after make carries a copy of whichever of them exist at
hexwire/build/..., so the installed `hexwire run` and `hexwire scenario` find them there; such a
wheel holds machine code and is tagged for this platform. A wheel built with none of them is pure
Python, and the installed product then says which file is missing (HEXWIRE_HOST_LIBS,
HEXWIRE_HIL_LIB and HEXWIRE_ELF_DIR point it at a build elsewhere)."""

import shutil
from pathlib import Path

from setuptools import Distribution, setup
from setuptools.command.bdist_wheel import bdist_wheel
from setuptools.command.build_py import build_py

HERE = Path(__file__).resolve().parent
# folder of build/ -> the files of it that the installed simulator loads
FIRMWARE = {"host": ["lib*.so"], "hil": ["libhexwire_avr.so"], "firmware": ["sensor.elf", "motor.elf"]}


def built_firmware() -> list[Path]:
    """The files of FIRMWARE that make has built, relative to build/."""
    return sorted(p.relative_to(HERE / "build") for d, globs in FIRMWARE.items() for g in globs
                  for p in (HERE / "build" / d).glob(g) if p.is_file())


class BuildPyWithFirmware(build_py):
    def run(self):
        editable = getattr(self, "editable_mode", False)  # an editable install reads build/ in place
        scratch = Path(self.build_lib).resolve()
        if not editable and (HERE / "build" / "setuptools") in scratch.parents:
            shutil.rmtree(scratch, ignore_errors=True)  # no file a checkout has lost goes into the wheel
        super().run()
        if editable:
            return
        for rel in built_firmware():
            dest = Path(self.build_lib) / "hexwire" / "build" / rel
            self.mkpath(str(dest.parent))
            self.copy_file(str(HERE / "build" / rel), str(dest))


class FirmwareDistribution(Distribution):
    def has_ext_modules(self):
        """Machine code that is no Python extension: installed to platlib, the wheel not pure."""
        return bool(built_firmware()) or super().has_ext_modules()


class PlatformWheel(bdist_wheel):
    """Tagged for this platform (any Python 3) when it carries firmware, pure Python otherwise."""

    def get_tag(self):
        python, abi, plat = super().get_tag()
        return (python, abi, plat) if self.root_is_pure else ("py3", "none", plat)


# setuptools' own scratch space apart from make's folders of build/
setup(distclass=FirmwareDistribution, cmdclass={"build_py": BuildPyWithFirmware, "bdist_wheel": PlatformWheel},
      options={"build": {"build_base": "build/setuptools"}})
