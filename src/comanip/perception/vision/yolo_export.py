"""Build an ONNX graph of a YOLO11-pose checkpoint without torch (batch 1, fixed input size).

The checkpoint's module tree (read by `checkpoint.load_checkpoint`) is walked layer by layer
as ultralytics' forward pass would run it; batch norms are folded into the convolutions.
The output is what `yolo export format=onnx` writes: (1, 5 + 3 K, N) rows of box centre,
size, person score and K keypoints (x, y, visibility), in input pixels. So one decoder
(`yolo_onnx`) serves this graph and the user's own ONNX exports.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from comanip.perception.vision import deps
from comanip.perception.vision.checkpoint import CheckpointError, Module, load_checkpoint

F32 = NDArray[np.float32]
OPSET = 17



class _Graph:
    """Accumulates ONNX nodes and initializers; tracks each tensor's (C, H, W)."""

    def __init__(self) -> None:
        self.onnx = deps.onnx()
        self.nodes: list[Any] = []
        self.inits: list[Any] = []
        self.shape: dict[str, tuple[int, ...]] = {}
        self._n = 0

    def name(self, hint: str) -> str:
        self._n += 1
        return f"{hint}_{self._n}"

    def const(self, value: NDArray[Any], hint: str = "c") -> str:
        name = self.name(hint)
        self.inits.append(self.onnx.numpy_helper.from_array(np.ascontiguousarray(value), name))
        return name

    def op(self, op_type: str, inputs: list[str], shape: tuple[int, ...] | None = None,
           n_out: int = 1, **attrs: Any) -> Any:
        outs = [self.name(op_type.lower()) for _ in range(n_out)]
        self.nodes.append(self.onnx.helper.make_node(op_type, inputs, outs, **attrs))
        if shape is not None:
            for o in outs:
                self.shape[o] = shape
        return outs[0] if n_out == 1 else outs

    # --- layers ----------------------------------------------------------------------------
    def conv2d(self, x: str, conv: Module, bn: Module | None = None) -> str:
        """Conv2d (+ BatchNorm folded into it)."""
        a = conv.attrs
        w = conv.params["weight"].astype(np.float64)
        b = conv.params.get("bias", np.zeros(w.shape[0])).astype(np.float64)
        if bn is not None:
            scale = bn.params["weight"] / np.sqrt(bn.params["running_var"] + bn.attrs["eps"])
            w = w * scale[:, None, None, None]
            b = (b - bn.params["running_mean"]) * scale + bn.params["bias"]
        c, h, wd = self.shape[x]
        (kh, kw), (sh, sw), (ph, pw) = a["kernel_size"], a["stride"], a["padding"]
        if tuple(a["dilation"]) != (1, 1):
            raise CheckpointError("dilated convolutions are not supported")
        out_shape = (w.shape[0], (h + 2 * ph - kh) // sh + 1, (wd + 2 * pw - kw) // sw + 1)
        return self.op("Conv", [x, self.const(w.astype(np.float32), "w"),
                                self.const(b.astype(np.float32), "b")], out_shape,
                       kernel_shape=[kh, kw], strides=[sh, sw], pads=[ph, pw, ph, pw],
                       group=int(a["groups"]))

    def silu(self, x: str) -> str:
        return self.op("Mul", [x, self.op("Sigmoid", [x], self.shape[x])], self.shape[x])

    def concat(self, xs: list[str]) -> str:
        c = sum(self.shape[x][0] for x in xs)
        return self.op("Concat", xs, (c, *self.shape[xs[0]][1:]), axis=1)

    def split(self, x: str, sizes: list[int]) -> list[str]:
        outs = self.op("Split", [x, self.const(np.array(sizes, np.int64))], None,
                       n_out=len(sizes), axis=1)
        for o, s in zip(outs, sizes, strict=True):
            self.shape[o] = (s, *self.shape[x][1:])
        return list(outs)

    def reshape(self, x: str, shape: tuple[int, ...]) -> str:
        return self.op("Reshape", [x, self.const(np.array(shape, np.int64))], None)

    def add(self, a: str, b: str) -> str:
        return self.op("Add", [a, b], self.shape.get(a))

    def module(self, m: Module, x: str) -> str:
        """Run one module as ultralytics' forward would."""
        k = m.kind
        if k in ("Conv", "DWConv"):
            y = self.conv2d(x, m["conv"], m["bn"])
            return self.silu(y) if m["act"].kind == "SiLU" else y
        if k == "Conv2d":
            return self.conv2d(x, m)
        if k in ("Sequential", "ModuleList"):
            for child in m.children.values():
                x = self.module(child, x)
            return x
        if k == "Bottleneck":
            y = self.module(m["cv2"], self.module(m["cv1"], x))
            return self.add(x, y) if m.attrs.get("add") else y
        if k in ("C2f", "C3k2"):
            ys = self.split(self.module(m["cv1"], x), [m.attrs["c"]] * 2)
            for child in m["m"].children.values():
                ys.append(self.module(child, ys[-1]))
            return self.module(m["cv2"], self.concat(ys))
        if k in ("C3", "C3k"):
            a = self.module(m["m"], self.module(m["cv1"], x))
            return self.module(m["cv3"], self.concat([a, self.module(m["cv2"], x)]))
        if k == "SPPF":
            ys = [self.module(m["cv1"], x)]
            pool = m["m"].attrs
            kk, pad = int(pool["kernel_size"]), int(pool["padding"])
            for _ in range(int(m.attrs.get("n", 3))):
                ys.append(self.op("MaxPool", [ys[-1]], self.shape[ys[-1]], kernel_shape=[kk, kk],
                                  strides=[1, 1], pads=[pad] * 4))
            y = self.module(m["cv2"], self.concat(ys))
            return self.add(x, y) if m.attrs.get("add") else y
        if k == "C2PSA":
            a, b = self.split(self.module(m["cv1"], x), [m.attrs["c"]] * 2)
            return self.module(m["cv2"], self.concat([a, self.module(m["m"], b)]))
        if k == "PSABlock":
            add = bool(m.attrs.get("add"))
            y = self.module(m["attn"], x)
            x = self.add(x, y) if add else y
            y = self.module(m["ffn"], x)
            return self.add(x, y) if add else y
        if k == "Attention":
            return self.attention(m, x)
        raise CheckpointError(f"unsupported module {k!r} in the checkpoint")

    def attention(self, m: Module, x: str) -> str:
        c, h, w = self.shape[x]
        heads, kd, hd = (int(m.attrs[n]) for n in ("num_heads", "key_dim", "head_dim"))
        qkv = self.reshape(self.module(m["qkv"], x), (1, heads, 2 * kd + hd, h * w))
        q, k, v = self.op("Split", [qkv, self.const(np.array([kd, kd, hd], np.int64))], None,
                          n_out=3, axis=2)
        attn = self.op("MatMul", [self.op("Transpose", [q], perm=[0, 1, 3, 2]), k])
        attn = self.op("Mul", [attn, self.const(np.array(m.attrs["scale"], np.float32))])
        attn = self.op("Softmax", [attn], axis=-1)
        out = self.op("MatMul", [v, self.op("Transpose", [attn], perm=[0, 1, 3, 2])])
        out = self.reshape(out, (1, c, h, w))
        self.shape[out] = (c, h, w)
        v_img = self.reshape(v, (1, c, h, w))
        self.shape[v_img] = (c, h, w)
        return self.module(m["proj"], self.add(out, self.module(m["pe"], v_img)))

    def pose_head(self, m: Module, feats: list[str]) -> str:
        """Pose head: DFL boxes, person score and keypoints decoded to input pixels."""
        reg_max, nk = int(m.attrs["reg_max"]), int(m.attrs["nk"])
        strides = [float(s) for s in np.asarray(m.attrs["stride"], dtype=np.float64)]
        boxes, scores, kpts, anchors, stride_of = [], [], [], [], []
        for i, f in enumerate(feats):
            _, h, w = self.shape[f]
            n = h * w
            boxes.append(self.reshape(self.module(m["cv2"][i], f), (1, 4 * reg_max, n)))
            scores.append(self.reshape(self.module(m["cv3"][i], f), (1, -1, n)))
            kpts.append(self.reshape(self.module(m["cv4"][i], f), (1, nk, n)))
            sy, sx = np.meshgrid(np.arange(h) + 0.5, np.arange(w) + 0.5, indexing="ij")
            anchors.append(np.stack([sx.ravel(), sy.ravel()]))
            stride_of.append(np.full(n, strides[i]))
        anchor = np.concatenate(anchors, axis=1)[None].astype(np.float32)  # (1, 2, N)
        stride = np.concatenate(stride_of)[None, None].astype(np.float32)  # (1, 1, N)
        n_all = anchor.shape[2]
        # DFL: each box side is the expectation of a softmax over reg_max bins.
        box = self.reshape(self.op("Concat", boxes, axis=2), (1, 4, reg_max, n_all))
        box = self.op("Softmax", [box], axis=2)
        bins = self.const(np.arange(reg_max, dtype=np.float32).reshape(1, 1, reg_max, 1))
        dist = self.op("ReduceSum", [self.op("Mul", [box, bins]),
                                     self.const(np.array([2], np.int64))], keepdims=0)
        lt, rb = self.op("Split", [dist, self.const(np.array([2, 2], np.int64))], n_out=2, axis=1)
        anchor_c, stride_c = self.const(anchor, "anchor"), self.const(stride, "stride")
        half = self.const(np.array(0.5, np.float32))
        centre = self.op("Add", [anchor_c, self.op("Mul", [self.op("Sub", [rb, lt]), half])])
        xywh = self.op("Mul", [self.op("Concat", [centre, self.op("Add", [lt, rb])], axis=1),
                               stride_c])
        score = self.op("Sigmoid", [self.op("Concat", scores, axis=2)])
        # Keypoints: (raw * 2 + anchor - 0.5) * stride; visibility through a sigmoid.
        k = self.reshape(self.op("Concat", kpts, axis=2), (1, nk // 3, 3, n_all))
        kxy, kv = self.op("Split", [k, self.const(np.array([2, 1], np.int64))], n_out=2, axis=2)
        two = self.const(np.array(2.0, np.float32))
        offset = self.const((anchor - 0.5)[:, None], "kanchor")  # (1, 1, 2, N)
        kxy = self.op("Mul", [self.op("Add", [self.op("Mul", [kxy, two]), offset]),
                              self.const(stride[:, None], "kstride")])
        kp = self.reshape(self.op("Concat", [kxy, self.op("Sigmoid", [kv])], axis=2),
                          (1, nk, n_all))
        return self.op("Concat", [xywh, score, kp], axis=1)


def yolo_pose_onnx(checkpoint: str | Path, imgsz: tuple[int, int]) -> bytes:
    """Serialized ONNX model of a YOLO11/v8-pose `.pt` checkpoint for input (height, width)."""
    h, w = imgsz
    if h % 32 or w % 32 or h <= 0 or w <= 0:
        raise ValueError(f"`imgsz` must be positive multiples of 32, got {imgsz}")
    ck = load_checkpoint(checkpoint)
    model = ck.get("ema") if isinstance(ck.get("ema"), Module) else ck.get("model")
    if not isinstance(model, Module) or "model" not in model.children:
        raise CheckpointError(f"{checkpoint} holds no ultralytics model")
    layers = list(model["model"].children.values())
    if not layers or layers[-1].kind != "Pose":
        raise CheckpointError(f"{checkpoint} is not a pose model (last layer "
                              f"{layers[-1].kind if layers else None})")
    g = _Graph()
    onnx = g.onnx
    x = "images"
    g.shape[x] = (3, h, w)
    outputs: list[str] = []
    for layer in layers:
        f = layer.attrs["f"]
        src = [outputs[j] if j >= 0 else (outputs[-1] if outputs else x)
               for j in (f if isinstance(f, list) else [f])]
        if layer.kind == "Pose":
            y = g.pose_head(layer, src)
        elif layer.kind == "Concat":
            y = g.concat(src)
        elif layer.kind == "Upsample":
            c, hh, ww = g.shape[src[0]]
            s = float(layer.attrs["scale_factor"])
            y = g.op("Resize", [src[0], "", g.const(np.array([1, 1, s, s], np.float32))],
                     (c, int(hh * s), int(ww * s)), mode="nearest")
        else:
            y = g.module(layer, src[0])
        outputs.append(y)
    n_out = 5 + int(layers[-1].attrs["nk"])
    graph = onnx.helper.make_graph(
        g.nodes, "yolo_pose",
        [onnx.helper.make_tensor_value_info("images", onnx.TensorProto.FLOAT, [1, 3, h, w])],
        [onnx.helper.make_tensor_value_info(outputs[-1], onnx.TensorProto.FLOAT,
                                            [1, n_out, None])],
        g.inits)
    proto = onnx.helper.make_model(graph, opset_imports=[onnx.helper.make_opsetid("", OPSET)],
                                   producer_name="comanip")
    proto.ir_version = 8
    return bytes(proto.SerializeToString())
