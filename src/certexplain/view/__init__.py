"""`certexplain view`: a page over a recorded trace (timeline, explanations, map, margins,
the dialogue's ask box), served by the standard library's http.server or written as one
self-contained file. The page draws what the engines answer; it never decides."""
