"""Channels to hivt-server and the unary Predict call."""

import grpc

from hivt.v1 import prediction_service_pb2, prediction_service_pb2_grpc

from .errors import HivtError

# server.max_message_bytes: inline HD maps and the answers of large scenes are MBs, over gRPC's
# 4 MiB default for received messages.
MAX_MESSAGE_BYTES = 16 * 1024 * 1024


def open_channel(target, credentials=None, options=()):
    """A channel to `target` (HOST:PORT): plaintext, or TLS with grpc.ssl_channel_credentials()."""
    all_options = [("grpc.max_send_message_length", MAX_MESSAGE_BYTES),
                   ("grpc.max_receive_message_length", MAX_MESSAGE_BYTES), *options]
    if credentials is None:
        return grpc.insecure_channel(target, options=all_options)
    return grpc.secure_channel(target, credentials, options=all_options)


def predict(target_or_channel, scenes, timeout_s=30.0):
    """Forecasts `scenes` (hivt.v1.Scene) with one Predict call; the PredictResponse.

    target_or_channel: "HOST:PORT" (a plaintext channel for this call) or a grpc.Channel.
    Raises HivtError with the call's status (INVALID_ARGUMENT names the first bad field).
    """
    request = prediction_service_pb2.PredictRequest(scenes=list(scenes))
    if isinstance(target_or_channel, str):
        with open_channel(target_or_channel) as channel:
            return _predict(channel, request, timeout_s)
    return _predict(target_or_channel, request, timeout_s)


def _predict(channel, request, timeout_s):
    stub = prediction_service_pb2_grpc.PredictionServiceStub(channel)
    try:
        return stub.Predict(request, timeout=timeout_s)
    except grpc.RpcError as error:
        raise HivtError.from_rpc_error(error) from None
