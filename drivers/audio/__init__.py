"""Real audio backends on sounddevice (PortAudio): the explorer's microphone and the nest's speaker.

``config`` holds the backends' settings and imports no audio library, so a configuration can be
validated on a machine without PortAudio; ``levels`` is the pure signal processing (RMS level,
high-pass filter, noise buffer, fades); ``devices`` is the only place that imports sounddevice
and translates its errors; ``microphone`` and ``speaker`` are the stream drivers; ``cli`` adds
``robot-runtime audio devices|level|noise``. Importing this package imports nothing heavy.
"""
