"""Seeds for the `pth` fuzz target, written by PyTorch: `python3 tests/data/pth/fuzz_seeds.py`.

`views_*.pth` also pin strided reads in tests/pth.rs: `t` is arange(12) as 3x4 transposed
(strides 1, 4), `row` its second row (offset 4), `half` it in float16, `ints` arange(3) int64,
`n` 7, `flag` True, `nested` a dict of one tensor.
"""
import os
from collections import OrderedDict

import torch

HERE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "../../../fuzz/corpus/pth")


def main():
    base = torch.arange(12, dtype=torch.float32).reshape(3, 4)
    views = OrderedDict(
        t=base.t(), row=base[1], half=base.half(), ints=torch.arange(3), n=7, flag=True,
        nested={"w": torch.ones(2)},
    )
    bn = torch.nn.BatchNorm2d(3).state_dict()
    for name, obj in (("views", views), ("bn", bn)):
        for fmt, legacy in (("zip", False), ("legacy", True)):
            path = os.path.join(HERE, f"{name}_{fmt}.pth")
            torch.save(obj, path, _use_new_zipfile_serialization=not legacy)
            print(path, os.path.getsize(path))


if __name__ == "__main__":
    main()
