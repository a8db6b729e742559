"""A sequence file's one-line description, as `pantilt sequences` lists it and the web console shows
it (`description:`, else the first sentence of its leading comment)."""
from __future__ import annotations


def description(path: str) -> str:
    """The file's `description:`, else the first sentence of its leading comment ('' if neither).
    The comment's first paragraph counts, up to an example command line (indented) or a blank
    comment line."""
    from ..sequence.reader import load_sequence  # on use: listing the commands stays light

    given = load_sequence(path).description
    if given:
        return " ".join(given.split())
    words: list[str] = []
    with open(path, encoding="utf-8", errors="replace") as handle:
        for line in handle:
            text = line.strip()
            if not text.startswith("#"):
                break
            body = text[1:]
            if not body.strip() or body.startswith("  "):   # end of paragraph, or an example
                if words:
                    break
                continue
            words.extend(body.split())
    paragraph = " ".join(words)
    end = paragraph.find(". ")
    return paragraph if end < 0 else paragraph[:end + 1]
