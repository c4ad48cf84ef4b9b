"""``teleassist run study``: the study web app as a teleassist service.

A thin shell: it subscribes to what the pages show or the protocol needs
(robot state, trial markers, decisions, measured actions, heartbeats),
hands each message to the engine on the web loop, and publishes what the
engine returns on the right key.
"""

from __future__ import annotations

import threading
from typing import Any

from teleassist.bus import Event, Publisher, Received
from teleassist.runtime.service import Service
from teleassist.schemas import Header, Stream, stream_of
from teleassist.services.study.config import StudyConfig
from teleassist.services.study.engine import StudyApp
from teleassist.services.study.web import WebServer

SUBSCRIBED = (Stream.STATE, Stream.TRIAL, Stream.DECISION, Stream.MEASURED, Stream.HEARTBEAT)


class StudyService(Service[StudyConfig]):
    kind = "study"
    Config = StudyConfig

    def setup(self) -> None:
        for stream in SUBSCRIBED:
            self.node.subscribe(stream, latency=False)
        self._publishers: dict[tuple[Stream, str], Publisher[Any]] = {}
        self._lock = threading.Lock()
        self.app = StudyApp(self.config, publish=self.publish, alive=self.node.alive, log=self.log, bus_session=self.context.session)
        self.web = WebServer(self.app, host=self.config.host, port=self.config.port, log=self.log)
        port = self.web.start()
        self.url = f"http://{self.config.host}:{port}/"
        self.log.info(
            "study web app up",
            extra={"fields": {"url": self.url, "participant_page": self.url + "participant", "state_dir": self.config.state_dir}},
        )

    def publish(self, msg: Header, name: str | None) -> None:
        """Publish on ``<stream>/<name>`` (default: this service's instance), declaring the publisher on first use."""
        stream = stream_of(msg)
        key = (stream, name or self.context.instance)
        with self._lock:
            pub = self._publishers.get(key)
            if pub is None:
                pub = self._publishers[key] = self.node.publisher(stream, key[1])
            pub.publish(msg, origin_ns=msg.origin_ns or None)

    def handle(self, event: Event) -> None:
        if isinstance(event, Received):
            self.web.call(self.app.on_bus, event.msg)

    def teardown(self) -> None:
        self.web.stop()
