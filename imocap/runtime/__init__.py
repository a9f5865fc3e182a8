"""Model runtime without torch: the pose model (ONNX BiRAE and its model card) in onnxruntime (:mod:`.pose_model`)."""
