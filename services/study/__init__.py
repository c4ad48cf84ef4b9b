"""The study service: the browser app a lab runs a participant's session with (paper section VII).

``teleassist run study --port 8080`` serves the experimenter console at
``http://127.0.0.1:8080/`` and the participant display at ``/participant``.
The protocol itself is a pure state machine (:mod:`.session`); the service
is a thin shell that carries it between the bus and the browser
(:mod:`.service`, :mod:`.web`).
"""

from teleassist.services.study.config import StudyConfig
from teleassist.services.study.service import StudyService

__all__ = ["StudyConfig", "StudyService"]
