"""Pin-display models: :class:`DeviceSpec` (geometry, levels, refresh, faults), presets,
the stateful :class:`~semsynth.device.display.PinDisplay`, and fitting a frame onto another
device (:mod:`semsynth.device.fit`)."""

from .spec import DeviceSpec, available_devices, load_device

__all__ = ["DeviceSpec", "available_devices", "load_device"]
