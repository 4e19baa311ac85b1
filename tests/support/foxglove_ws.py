"""A minimal Foxglove WebSocket client for the live-view tests (``websockets``, sync API).

It speaks what the foxglove-sdk server speaks (subprotocol ``foxglove.sdk.v1``): reads
``serverInfo`` and ``advertise``, subscribes to every advertised channel and decodes the binary
``messageData`` frames (opcode 1: subscription id u32, log time u64 ns, payload; little endian).
"""

from __future__ import annotations

import json
import socket
import struct
import time
from collections import defaultdict
from collections.abc import Callable
from typing import Any

from websockets.exceptions import ConnectionClosed
from websockets.sync.client import ClientConnection, connect

SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]
MESSAGE_DATA = 1


def free_port() -> int:
    """A TCP port on loopback that nothing listens on (picked by the kernel, then released)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


class LiveClient:
    """Connects, learns the advertised channels, subscribes to all, collects messages by topic."""

    def __init__(self, url: str, timeout: float = 10.0) -> None:
        self._connection = connect(url, subprotocols=SUBPROTOCOLS,  # type: ignore[arg-type]
                                   open_timeout=timeout)
        self.ws: ClientConnection = self._connection.__enter__()
        self.channels: dict[str, dict[str, Any]] = {}
        self.server_info: dict[str, Any] = {}
        self.messages: dict[str, list[tuple[int, bytes]]] = defaultdict(list)
        self._by_subscription: dict[int, str] = {}

    def read_advertised(self, expected: int, timeout: float = 10.0) -> dict[str, dict[str, Any]]:
        """Read control messages until ``expected`` channels are advertised (or the timeout)."""
        deadline = time.monotonic() + timeout
        while len(self.channels) < expected and time.monotonic() < deadline:
            self._receive(deadline - time.monotonic())
        return self.channels

    def subscribe_all(self) -> None:
        """Subscribe to every advertised channel (subscription id = position)."""
        subscriptions = []
        for index, (topic, channel) in enumerate(sorted(self.channels.items())):
            subscriptions.append({"id": index, "channelId": channel["id"]})
            self._by_subscription[index] = topic
        self.ws.send(json.dumps({"op": "subscribe", "subscriptions": subscriptions}))

    def wait_for(self, condition: Callable[[LiveClient], bool], timeout: float,
                 feed: Callable[[], None] | None = None) -> bool:
        """Receive until ``condition(self)`` holds (calling ``feed`` between reads).

        After each wait every frame already sent is read too, so that the condition judges the
        newest messages, not ones from feeds long past (a feed makes several messages)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if condition(self):
                return True
            if feed is not None:
                feed()
            if self._receive(min(0.1, max(deadline - time.monotonic(), 0.0))):
                for _ in range(1000):
                    if not self._receive(0.0):
                        break
        return condition(self)

    def json(self, topic: str) -> list[dict[str, Any]]:
        """The JSON messages received on ``topic``."""
        return [json.loads(payload) for _, payload in self.messages.get(topic, [])]

    def _receive(self, timeout: float) -> bool:
        """Read one frame, waiting up to ``timeout`` [s]; False if none came."""
        try:
            frame = self.ws.recv(timeout=max(timeout, 0.0))
        except TimeoutError:
            return False
        except ConnectionClosed:
            raise AssertionError("the live view closed the connection") from None
        if isinstance(frame, str):
            message = json.loads(frame)
            if message.get("op") == "serverInfo":
                self.server_info = message
            elif message.get("op") == "advertise":
                for channel in message["channels"]:
                    self.channels[channel["topic"]] = channel
            return True
        if frame and frame[0] == MESSAGE_DATA:
            subscription, log_time = struct.unpack_from("<IQ", frame, 1)
            topic = self._by_subscription.get(subscription)
            if topic is not None:
                self.messages[topic].append((log_time, bytes(frame[13:])))
        return True

    def close(self) -> None:
        """Close the connection."""
        self._connection.__exit__(None, None, None)
