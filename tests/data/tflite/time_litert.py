"""Times the authors' runtime on the bundled TFLite files, for the bench table of docs/performance.md:
median of N invocations after 3 warm-ups, per thread count, with and without the XNNPACK
delegate. Run in the same sitting as `wgdepth bench` (numbers on a shared machine drift).

    /tmp/venv/bin/python tests/data/tflite/time_litert.py [N [FILE...]]
"""
import statistics
import sys
import time

import numpy as np
from ai_edge_litert.interpreter import Interpreter, OpResolverType

N = int(sys.argv[1]) if len(sys.argv) > 1 else 10
for name in sys.argv[2:] or [
    "weights/optimized_pydnet++.tflite",
    "weights/fastdepth_quant.tflite",
    "weights/pydnet_kitti.tflite",
]:
    for threads in (2, 1):
        for resolver, label in [
            (OpResolverType.AUTO, "XNNPACK"),
            (OpResolverType.BUILTIN_WITHOUT_DEFAULT_DELEGATES, "builtin"),
        ]:
            it = Interpreter(name, num_threads=threads, experimental_op_resolver_type=resolver)
            it.allocate_tensors()
            d = it.get_input_details()[0]
            it.set_tensor(d["index"], np.random.default_rng(0).random(d["shape"], np.float32))
            for _ in range(3):
                it.invoke()
            times = []
            for _ in range(N):
                t = time.perf_counter()
                it.invoke()
                times.append((time.perf_counter() - t) * 1e3)
            print(f"{name:40s} threads {threads} {label:8s} median {statistics.median(times):8.2f} ms")
