"""The study stage: the browser app a lab runs a participant's session with (paper section VII).

``teleassist run study --port 8080`` serves the experimenter console at
``http://127.0.0.1:8080/`` and the participant display at ``/participant``.
The protocol is a pure state machine (:mod:`.core`, with :mod:`.plan`,
:mod:`.questionnaires`, :mod:`.requests` and :mod:`.state`); :mod:`.config` is
``[services.study]``, :mod:`.factory` builds what a session needs, and the
service shell (:mod:`.service`, :mod:`.engine`, :mod:`.web`) carries it between
the bus and the browser.
"""
