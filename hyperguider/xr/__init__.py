"""The XR bridge: serves the WebXR client (web/, built into ./static) and connects headsets to
the same Session the desktop app shows. Protocol: docs/xr-protocol.md; setup: docs/xr.md."""

from ._http import static_dir as static_dir
from .cert import make_self_signed as make_self_signed
from .protocol import PROTOCOL as PROTOCOL
from .protocol import ProtocolError as ProtocolError
from .server import XRBridge as XRBridge
from .server import XRError as XRError
