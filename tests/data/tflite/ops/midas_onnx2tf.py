"""MiDaS small's architecture (1/16 of the channels) as onnx2tf converts an ONNX export to
TFLite, with LiteRT's output: the route by which MiDaS's own `.tflite` release was made
(ONNX, then TensorFlow, then TFLite), NHWC throughout, its weights transposed by the
converter, its output squeezed to `[1, H, W]`.

    pip install onnx2tf onnx_graphsurgeon sng4onnx psutil tensorflow-cpu ai-edge-litert numpy
    python3 tests/data/tflite/ops/midas_onnx2tf.py

Input: `tests/data/onnx/midas_small_1_16.onnx` (written by `tests/data/onnx/make.py`).
Writes `midas_small_1_16.tflite` (float32), `midas_small_1_16_input.npy` (NHWC, a seeded image
ImageNet-normalised) and `midas_small_1_16_output.npy` (`[1, H, W, 1]`). onnx2tf checks its
conversion on sample images it would download; a seeded stand-in is written in the work folder
first, so nothing is fetched.
"""
import os
import shutil
import subprocess
import tempfile

import numpy as np
from ai_edge_litert.interpreter import Interpreter

HERE = os.path.dirname(os.path.abspath(__file__))
SOURCE = os.path.join(HERE, "..", "..", "onnx", "midas_small_1_16.onnx")
NAME = "midas_small_1_16"


def main():
    with tempfile.TemporaryDirectory() as work:
        sample = "calibration_image_sample_data_20x128x128x3_float32.npy"
        rng = np.random.RandomState(0)
        np.save(os.path.join(work, sample), rng.rand(20, 128, 128, 3).astype(np.float32))
        # onnx2tf rewrites the file it is given (its simplified graph): a copy.
        source = os.path.join(work, f"{NAME}.onnx")
        shutil.copy(SOURCE, source)
        out = os.path.join(work, "out")
        subprocess.run(
            ["onnx2tf", "-i", source, "-o", out, "-n"],
            cwd=work,
            check=True,
            stdout=subprocess.DEVNULL,
        )
        shutil.copy(os.path.join(out, f"{NAME}_float32.tflite"), os.path.join(HERE, f"{NAME}.tflite"))
    it = Interpreter(model_path=os.path.join(HERE, f"{NAME}.tflite"))
    it.allocate_tensors()
    i, o = it.get_input_details()[0], it.get_output_details()[0]
    image = np.random.RandomState(7).rand(*i["shape"]).astype(np.float32)
    mean = np.array([0.485, 0.456, 0.406], np.float32)
    std = np.array([0.229, 0.224, 0.225], np.float32)
    x = ((image - mean) / std).astype(np.float32)
    it.set_tensor(i["index"], x)
    it.invoke()
    y = it.get_tensor(o["index"])
    np.save(os.path.join(HERE, f"{NAME}_input.npy"), x)
    np.save(os.path.join(HERE, f"{NAME}_output.npy"), y.reshape(*y.shape, 1).astype(np.float32))
    print(f"{NAME}.tflite: input {list(i['shape'])}, output {list(o['shape'])}, peak {np.abs(y).max():.3f}")


if __name__ == "__main__":
    main()
