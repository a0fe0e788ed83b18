//! Fanuc Remote Motion Interface: packets, framing (JSON ended by CRLF) and the client,
//! shared by the real cell and the twin's controller.
