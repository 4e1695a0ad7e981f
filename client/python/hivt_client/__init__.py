"""hivt_client: Python access to hivt-server (hivt.v1 over gRPC) for planner prototypes.

The hivt.v1 messages come from the stubs the build generates (build/<preset>/python); put that
folder and client/python on PYTHONPATH (client/python/README.md).
"""

from .client import MAX_MESSAGE_BYTES, open_channel, predict
from .errors import HivtError, status_code
from .session import MAX_REPLAY_FRAMES, Session

__all__ = ["HivtError", "MAX_MESSAGE_BYTES", "MAX_REPLAY_FRAMES", "Session", "open_channel",
           "predict", "status_code"]
