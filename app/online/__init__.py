"""Online sessions: the study exported for the participant's browser (`bundle`), the server
that records it (`server`), and the session each participant's link runs (`session`)."""
