"""``PolicyModule``: a TensorDictModule that writes the tensors its module returns as they are.

tensordict 0.14.3's ``TensorDictModule`` passes every output through ``TensorDict.from_any``, which for a plain
tensor ends in ``importlib.util.find_spec("pandas")``, a scan of ``sys.path`` (~30 us, ~75 us for the whole
call). A batch-1 policy query writes 15 outputs, so a state-only evaluation step (a query every control step with
temporal ensemble, ~5 ms) spent about a fifth of its time there (`bench/eval.py`). Tensors are written directly;
any other output, a caller-provided output tensordict or a non-in-place module takes the library's path unchanged.
"""

from __future__ import annotations

from collections.abc import Iterable

from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule
from tensordict.utils import NestedKey
from torch import Tensor


class PolicyModule(TensorDictModule):
    """A ``TensorDictModule`` whose tensor outputs skip ``TensorDict.from_any`` (an identity for tensors)."""

    def _write_to_tensordict(
        self,
        tensordict: TensorDictBase,
        tensors: list[Tensor],
        tensordict_out: TensorDictBase | None = None,
        out_keys: Iterable[NestedKey] | None = None,
    ) -> TensorDictBase:
        keys = list(self.out_keys_source if out_keys is None else out_keys)
        plain = tensordict_out is None and self.inplace is True and len(keys) == len(tensors)
        if not plain or not all(isinstance(t, Tensor) for t in tensors):
            return super()._write_to_tensordict(tensordict, tensors, tensordict_out, out_keys)
        for key, tensor in zip(keys, tensors, strict=True):
            if key != "_":
                tensordict.set(key, tensor)
        return tensordict
