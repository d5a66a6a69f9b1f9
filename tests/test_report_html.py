"""The report's HTML is its Markdown rendered by markdown-it: headings with the anchors the
Markdown's links use, GFM tables, each image with its caption one figure with the PNG embedded,
the contents line a nav, inline Markdown (code, links, emphasis) as HTML and raw HTML escaped."""

from __future__ import annotations

import base64
import zlib

from milrig.reproduction import report


def _png(path) -> None:
    """A 1x1 PNG (no matplotlib: the test stays quick)."""
    def chunk(kind: bytes, data: bytes) -> bytes:
        return (len(data).to_bytes(4, "big") + kind + data
                + zlib.crc32(kind + data).to_bytes(4, "big"))
    ihdr = (1).to_bytes(4, "big") * 2 + bytes([8, 2, 0, 0, 0])
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr)
                     + chunk(b"IDAT", zlib.compress(b"\x00\xff\x00\x00")) + chunk(b"IEND", b""))


def test_the_blocks_render_as_the_structure_of_the_report(tmp_path):
    _png(tmp_path / "fig01_x.png")
    bl = [("h", 1, "A report"), ("toc",), ("h", 2, "Table 1: one `kind`"),
          ("p", "See [the docs](../docs/x.md#a-b), **bold** and <script>x</script>."),
          ("table", ["kind", "RMS(e2) (N)"], [["complete", "2.7 ± 0.1"], ["a|b", "`c`"]]),
          ("img", str(tmp_path / "fig01_x.png"), "Fig. 1 - what to see: *the* spike (+- 2 N).")]
    text = report.render_html(bl, tmp_path)
    assert text.startswith("<!DOCTYPE html>") and text.rstrip().endswith("</body></html>")
    assert "<h1 id='a-report'>A report</h1>" in text
    assert "<h2 id='table-1-one-kind'>Table 1: one <code>kind</code></h2>" in text
    assert "<nav>Contents: <a href=\"#table-1-one-kind\">Table 1: one <code>kind</code></a></nav>" in text
    assert '<a href="../docs/x.md#a-b">the docs</a>' in text and "<strong>bold</strong>" in text
    assert "<script>" not in text and "&lt;script&gt;" in text
    assert "<th>RMS(e2) (N)</th>" in text and "<td>a|b</td>" in text and "<td><code>c</code></td>" in text
    data = base64.b64encode((tmp_path / "fig01_x.png").read_bytes()).decode("ascii")
    assert (f"<figure id='fig01_x'><img alt='fig01_x' src='data:image/png;base64,{data}'>"
            "<figcaption>Fig. 1 - what to see: *the* spike (+- 2 N).</figcaption></figure>") in text
    assert text.index("</table>") < text.index("<figure")
