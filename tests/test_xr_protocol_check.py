"""The WebXR client checks `hello.protocol`: a server speaking another protocol version is
refused with a message on the page, and the page stops instead of misreading its frames."""

from __future__ import annotations

import pytest
from _app_scenes import tiny_scene
from _xr_page import wait_js

from hyperguider.app import free_port
from hyperguider.session import Session
from hyperguider.xr import XRBridge, protocol

pytestmark = pytest.mark.browser


def test_the_client_refuses_a_server_of_another_protocol_version(browser, monkeypatch):
    other = protocol.PROTOCOL + 1
    monkeypatch.setattr(protocol, "PROTOCOL", other)  # what the bridge says in `hello`
    session = Session(tiny_scene())
    bridge = XRBridge(lambda: session, port=free_port())
    page = browser.new_page(viewport={"width": 480, "height": 360})
    try:
        page.goto(bridge.url)
        why = wait_js(page, "window.__hgxr && __hgxr.refused", timeout=120)
        assert f"XR protocol {other}, this page {other - 1}" in why
        assert page.text_content("#protocol-error") == why  # visible on the page
        assert page.evaluate("() => __hgxr.app.bridge.stopped")  # no reconnect loop
        assert page.evaluate("() => __hgxr.version") == -1  # no frame after hello was read
    finally:
        page.close()
        bridge.close()
        session.close()
