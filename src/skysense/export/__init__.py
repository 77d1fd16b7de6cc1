"""torch -> ONNX export in Ultralytics' YOLOv8-seg layout, with metadata and a parity check.

Import the submodules directly (``skysense.export.onnx_export``); they need the ``[train]``
extra (torch, onnx), which is why nothing heavy is imported here.
"""

__all__ = ["check_parity", "export_onnx", "set_model_conf", "write_fixed_output_model"]


def __getattr__(name: str):
    if name == "export_onnx":
        from skysense.export.onnx_export import export_onnx

        return export_onnx
    if name == "check_parity":
        from skysense.export.parity import check_parity

        return check_parity
    if name == "set_model_conf":
        from skysense.export.operating_point import set_model_conf

        return set_model_conf
    if name == "write_fixed_output_model":
        from skysense.export.fixed_model import write_fixed_output_model

        return write_fixed_output_model
    raise AttributeError(name)
