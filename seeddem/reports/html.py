"""A report's markdown as one self-contained HTML page: every picture inline, nothing to fetch.

Covers the markdown our reports write: ``#`` headings, paragraphs, ``-``/``*`` lists, pipe tables, fenced code,
``![alt](path)`` images (read from disk, embedded as base64 data URIs), ``[text](link)`` links, ``**bold**`` and
```code```. A missing picture is shown as a red note naming the file, never silently dropped. The page marks
``<body data-images="N loaded of M">`` once every image has decoded, so a headless browser can check it
(tests/test_demo.py).
"""
import base64
import html
import re
from pathlib import Path

_MIME = {".png": "image/png", ".jpg": "image/jpeg", ".jpeg": "image/jpeg", ".svg": "image/svg+xml"}
_IMG = re.compile(r"!\[([^\]]*)\]\(([^)\s]+)\)")
_LINK = re.compile(r"\[([^\]]+)\]\(([^)\s]+)\)")

STYLE = """body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;line-height:1.45;color:#222}
table{border-collapse:collapse;margin:1em 0;font-size:90%}td,th{border:1px solid #bbb;padding:.25em .5em}
th{background:#eee}img{max-width:100%;margin:.5em 0}code,pre{background:#f4f4f4}pre{padding:.5em;overflow:auto}
.missing{color:#b00;font-weight:bold}"""

LOAD_CHECK = """<script>
window.addEventListener('load', function () {
  var imgs = Array.prototype.slice.call(document.images);
  var ok = imgs.filter(function (i) { return i.complete && i.naturalWidth > 0; }).length;
  document.body.setAttribute('data-images', ok + ' loaded of ' + imgs.length);
});
</script>"""


def _image(alt, src, base):
    p = (Path(base) / src) if not Path(src).is_absolute() else Path(src)
    mime = _MIME.get(p.suffix.lower())
    if mime is None or not p.is_file():
        return f'<span class="missing">[missing picture: {html.escape(src)}]</span>'
    data = base64.b64encode(p.read_bytes()).decode()
    return f'<img alt="{html.escape(alt)}" src="data:{mime};base64,{data}">'


def inline(text, base):
    """One line of markdown inline markup -> HTML (images embedded)."""
    parts, pos = [], 0
    for m in _IMG.finditer(text):
        parts.append(_inline_text(text[pos:m.start()]))
        parts.append(_image(m.group(1), m.group(2), base))
        pos = m.end()
    parts.append(_inline_text(text[pos:]))
    return "".join(parts)


def _inline_text(t):
    t = html.escape(t, quote=False)
    t = re.sub(r"`([^`]+)`", r"<code>\1</code>", t)
    t = re.sub(r"\*\*([^*]+)\*\*", r"<strong>\1</strong>", t)
    return _LINK.sub(lambda m: f'<a href="{m.group(2)}">{m.group(1)}</a>', t)


def _cells(line):
    return [c.strip() for c in line.strip().strip("|").split("|")]


def to_html(markdown, base, title="report"):
    """The page for ``markdown`` whose relative picture paths are relative to ``base``."""
    out, lines, i = [], markdown.splitlines(), 0
    para = []

    def flush():
        if para:
            out.append("<p>" + " ".join(inline(l, base) for l in para) + "</p>")
            para.clear()

    while i < len(lines):
        line = lines[i]
        s = line.strip()
        if s.startswith("```"):
            flush()
            j = i + 1
            while j < len(lines) and not lines[j].strip().startswith("```"):
                j += 1
            out.append("<pre><code>" + html.escape("\n".join(lines[i + 1:j])) + "</code></pre>")
            i = j + 1
            continue
        m = re.match(r"(#{1,6})\s+(.*)", s)
        if m:
            flush()
            n = len(m.group(1))
            out.append(f"<h{n}>{inline(m.group(2), base)}</h{n}>")
        elif s.startswith("|") and i + 1 < len(lines) and re.match(r"^\|?\s*:?-{2,}", lines[i + 1].strip()):
            flush()
            head = _cells(s)
            rows = []
            i += 2
            while i < len(lines) and lines[i].strip().startswith("|"):
                rows.append(_cells(lines[i]))
                i += 1
            out.append("<table><tr>" + "".join(f"<th>{inline(c, base)}</th>" for c in head) + "</tr>"
                       + "".join("<tr>" + "".join(f"<td>{inline(c, base)}</td>" for c in r) + "</tr>" for r in rows)
                       + "</table>")
            continue
        elif re.match(r"[-*]\s+", s):
            flush()
            items = []
            while i < len(lines) and re.match(r"\s*[-*]\s+", lines[i]):
                items.append(re.sub(r"^\s*[-*]\s+", "", lines[i]))
                i += 1
                while i < len(lines) and lines[i].startswith("  ") and lines[i].strip() \
                        and not re.match(r"\s*[-*]\s+", lines[i]):
                    items[-1] += " " + lines[i].strip()
                    i += 1
            out.append("<ul>" + "".join(f"<li>{inline(t, base)}</li>" for t in items) + "</ul>")
            continue
        elif not s:
            flush()
        else:
            para.append(s)
        i += 1
    flush()
    return ("<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>" + html.escape(title)
            + f"</title><style>{STYLE}</style></head>\n<body>\n" + "\n".join(out) + "\n" + LOAD_CHECK
            + "\n</body></html>\n")
