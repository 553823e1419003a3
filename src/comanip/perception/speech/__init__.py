"""Offline speech: microphone/WAV -> noise suppressor -> endpointer -> recogniser -> gate ->
controller node, and the node's replies spoken back.

audio (sources, endpointing, noise), denoise (WebRTC noise suppression where the stream is
noisy), grammar (JSGF from the command language), asr
(pocketsphinx; optional faster-whisper, alone or as a second opinion), pipeline (streaming
recognition, early "stop"), gate (confirmation, wake word, push-to-talk), tts (espeak-ng,
flite, piper; the TTS node), inloop (the simulated operator speaking real audio), cli
(`comanip speech`, `comanip listen`).
Heavy dependencies (the `speech` extra) are imported only when used.
"""
