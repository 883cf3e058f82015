"""gearwear-ccx: wear of polymer spur gears with CalculiX, compared with VDI 2736."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("gearwear-ccx")
except PackageNotFoundError:  # running from a source tree without installation
    __version__ = "0.0.0+source"
