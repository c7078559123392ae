"""The optional torch backend: the generator computed with torch (CPU or GPU), the trainable
networks it shares with training, and the authors' ``.pth`` files read with torch.

Shipped in the extension but imported only when chosen (``load_generator(..., backend="torch")``
or a ``.pth`` read where torch is installed); everything else runs on numpy alone.

- :mod:`.generator`: :class:`TorchGenerator`, the same interface as ``NumpyGenerator``, whose
  results agree with it to float32 rounding;
- :mod:`.networks`: the ``nn.Module`` generator and discriminator (training builds on them);
- :mod:`.pth`: ``torch.load(weights_only=True)`` of the authors' checkpoints.
"""

from .generator import TorchGenerator, check_device, export_generator

__all__ = ["TorchGenerator", "check_device", "export_generator"]
