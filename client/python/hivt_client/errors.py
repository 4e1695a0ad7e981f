"""The one exception of hivt_client: a call or stream that ended with a gRPC status."""

import grpc

_CODE_OF_NUMBER = {code.value[0]: code for code in grpc.StatusCode}


def status_code(number):
    """The grpc.StatusCode of a numeric code, as FrameStatus.code carries it."""
    return _CODE_OF_NUMBER.get(number, grpc.StatusCode.UNKNOWN)


class HivtError(Exception):
    """A call or session that ended with a status other than OK.

    code: grpc.StatusCode; details: the server's message, "<reason>: <field path>: <what>";
    reason: its ErrorReason name ("invalid_frame", "map_unavailable"), "" if it has none;
    retry_after_ms: the server's retry-after-ms trailer (RESOURCE_EXHAUSTED), else None.
    """

    def __init__(self, code, details, trailing_metadata=()):
        self.code = code
        self.details = details or ""
        self.trailing_metadata = tuple(trailing_metadata or ())
        super().__init__(f"{code.name}: {self.details}")

    @classmethod
    def from_rpc_error(cls, error):
        return cls(error.code(), error.details(), error.trailing_metadata())

    @property
    def reason(self):
        head, separator, _ = self.details.partition(": ")
        is_reason = head.replace("_", "").isalpha() and head.islower()
        return head if separator and is_reason else ""

    @property
    def retry_after_ms(self):
        for key, value in self.trailing_metadata:
            if key == "retry-after-ms":
                return int(value)
        return None
