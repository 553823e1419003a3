"""An ONNX Runtime (.ort, flatbuffer) model read back into ONNX, so that it can be optimised.

onnxruntime does not constant-fold a model in its own format: the int8 weights of the
Moonshine files in `moonshine-cpp` are cast, shifted, scaled and transposed again at every
decoder step (70 % of a step, about 80 ms on two cores). Read back as ONNX and loaded with
the full graph optimisation, those chains fold once into float weights at load.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

_SCALARS = {1: "f", 2: "i", 3: "s"}  # fbs AttributeType -> field holding the value


def _str(b: bytes | None) -> str:
    return b.decode() if b else ""


def _tensor(t: Any) -> Any:
    from onnx import helper

    dims = [t.Dims(i) for i in range(t.DimsLength())]
    if t.StringDataLength():
        return helper.make_tensor(_str(t.Name()), 8, dims,
                                  [t.StringData(i) for i in range(t.StringDataLength())])
    return helper.make_tensor(_str(t.Name()), t.DataType(), dims,
                              t.RawDataAsNumpy().tobytes(), raw=True)


def _value_info(v: Any) -> Any:
    from onnx import helper
    from onnxruntime.tools.ort_format_model.ort_flatbuffers_py import fbs

    name, info = _str(v.Name()), v.Type()
    if info is None or info.ValueType() != fbs.TypeInfoValue.TypeInfoValue.tensor_type:
        return helper.make_empty_tensor_value_info(name)
    tt = fbs.TensorTypeAndShape.TensorTypeAndShape()
    tt.Init(info.Value().Bytes, info.Value().Pos)
    shape = tt.Shape()
    dims: list[Any] | None = None
    if shape is not None:
        dims = []
        for i in range(shape.DimLength()):
            d = shape.Dim(i).Value()
            if d is None or d.DimType() == 0:
                dims.append(None)
            else:
                dims.append(d.DimValue() if d.DimType() == 1 else _str(d.DimParam()))
    return helper.make_tensor_value_info(name, tt.ElemType(), dims)


def _attribute(a: Any) -> Any:
    from onnx import helper

    name, kind = _str(a.Name()), a.Type()
    if kind in _SCALARS:
        value: Any = {1: a.F, 2: a.I, 3: lambda: a.S()}[kind]()
    elif kind == 4:
        value = _tensor(a.T())
    elif kind == 5:
        value = _graph(a.G())
    elif kind == 6:
        value = [a.Floats(i) for i in range(a.FloatsLength())]
    elif kind == 7:
        value = [a.Ints(i) for i in range(a.IntsLength())]
    elif kind == 8:
        value = [a.Strings(i) for i in range(a.StringsLength())]
    elif kind == 9:
        value = [_tensor(a.Tensors(i)) for i in range(a.TensorsLength())]
    elif kind == 10:
        value = [_graph(a.Graphs(i)) for i in range(a.GraphsLength())]
    else:
        raise ValueError(f"attribute {name!r} of unsupported type {kind}")
    return helper.make_attribute(name, value)


def _graph(g: Any) -> Any:
    from onnx import helper

    infos = {_str(g.NodeArgs(i).Name()): g.NodeArgs(i) for i in range(g.NodeArgsLength())}
    initializers = [_tensor(g.Initializers(i)) for i in range(g.InitializersLength())]
    nodes = []
    for i in range(g.NodesLength()):
        n = g.Nodes(i)
        if n.Type() != 0:
            raise ValueError(f"node {_str(n.Name())!r} is fused for an execution provider")
        nodes.append(helper.make_node(
            _str(n.OpType()), [_str(n.Inputs(j)) for j in range(n.InputsLength())],
            [_str(n.Outputs(j)) for j in range(n.OutputsLength())], name=_str(n.Name()),
            domain=_str(n.Domain()),
        ))
        nodes[-1].attribute.extend(_attribute(n.Attributes(j))
                                   for j in range(n.AttributesLength()))
    inputs = [_value_info(infos[_str(g.Inputs(i))]) for i in range(g.InputsLength())]
    outputs = [_value_info(infos[_str(g.Outputs(i))]) for i in range(g.OutputsLength())]
    return helper.make_graph(nodes, "graph", inputs, outputs, initializers)


def ort_to_onnx(path: str | Path) -> bytes:
    """The serialised ONNX model of an .ort file."""
    from onnx import helper
    from onnxruntime.tools.ort_format_model.ort_flatbuffers_py import fbs

    buf = Path(path).read_bytes()
    model = fbs.InferenceSession.InferenceSession.GetRootAs(buf, 0).Model()
    opsets = [helper.make_opsetid(_str(model.OpsetImport(i).Domain()),
                                  model.OpsetImport(i).Version())
              for i in range(model.OpsetImportLength())]
    proto = helper.make_model(_graph(model.Graph()), opset_imports=opsets,
                              ir_version=model.IrVersion())
    return bytes(proto.SerializeToString())
