"""Who may connect (hyperguider/access.py, hyperguider/serve.py's `Access`): the same-origin
rule both ports apply, and the token settings `serve` accepts. No server is started."""

from __future__ import annotations

import pytest
from websockets.datastructures import Headers

from hyperguider.access import AccessError, OriginPolicy, check_token, is_loopback
from hyperguider.cli import main
from hyperguider.serve import Access


def test_the_origin_must_be_the_ports_own():
    p = OriginPolicy("http", "127.0.0.1", 8080)
    for ok in ("http://127.0.0.1:8080", "http://localhost:8080", "http://[::1]:8080", None):
        assert p.origin_ok(ok), ok
    for bad in (
        "http://evil.example",
        "http://evil.example:8080",
        "https://127.0.0.1:8080",  # another scheme is another origin
        "http://127.0.0.1:8081",  # the XR port is not the desktop's
        "http://127.0.0.1",
        "null",  # sandboxed frames and file:// pages
        "",
        "http://127.0.0.1:99999",
    ):
        assert not p.origin_ok(bad), bad
    tls = OriginPolicy("https", "127.0.0.1", 443, ["https://ops.example"])
    assert tls.origin_ok("https://127.0.0.1") and tls.origin_ok("https://ops.example:443/")
    assert not tls.origin_ok("http://ops.example")
    with pytest.raises(AccessError, match="not scheme://host"):
        OriginPolicy("http", "127.0.0.1", 8080, ["ops.example"])


def test_on_loopback_the_host_must_be_the_loopback():
    p = OriginPolicy("http", "127.0.0.1", 8080)
    assert p.host_ok("127.0.0.1:8080") and p.host_ok("localhost:8080") and p.host_ok("[::1]:8080")
    assert not p.host_ok("evil.example:8080") and not p.host_ok(None)
    assert p.refusal(Headers([("Host", "localhost:8080")])) is None
    assert p.refusal(Headers([("Host", "evil.example:8080")])) == "host not allowed"
    two = Headers([("Host", "127.0.0.1:8080"), ("Origin", "http://a"), ("Origin", "http://b")])
    assert p.refusal(two) == "repeated Host or Origin header"
    lan = OriginPolicy("http", "192.168.1.20", 8080)
    assert lan.host_ok("hg.local:8080")  # off loopback the token guards, any name may reach it
    assert not lan.origin_ok("http://127.0.0.1:8080") and lan.origin_ok("http://192.168.1.20:8080")
    assert is_loopback("::1") and not is_loopback("0.0.0.0")


def test_a_token_by_default_and_none_only_on_loopback():
    a, b = Access.for_host("127.0.0.1", None), Access.for_host("127.0.0.1", None)
    assert a.token and b.token and a.token != b.token and len(a.token) >= 16
    assert Access.for_host("0.0.0.0", "operator-secret").token == "operator-secret"
    assert Access.for_host("localhost", None, no_token=True).token is None
    with pytest.raises(AccessError, match="loopback only"):
        Access.for_host("0.0.0.0", None, no_token=True)
    with pytest.raises(AccessError, match="contradict"):
        Access.for_host("127.0.0.1", "operator-secret", no_token=True)
    for bad in ("short", "with space x", "semi;colon1", "ünïcode-token"):
        with pytest.raises(AccessError, match="at least 8 characters"):
            check_token(bad)


def test_serve_refuses_no_token_off_loopback_before_loading(capsys):
    assert main(["serve", "--host", "0.0.0.0", "--no-token", "--scene", "no-such-scene"]) == 2
    assert "--no-token is for loopback only" in capsys.readouterr().err
