"""The 3D replay (viser): what a session replays (`replay`), one session's server (`session`),
the sessions of a process (`hub`), the viewer process of `regenlab serve` and its client
(`process`), and the authenticated proxy the browser reaches them through (`proxy`)."""
