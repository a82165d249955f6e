"""Every relative link in the README and docs/ names a file of the checkout, and a heading where it has
an anchor (GitHub's rule: lower case, punctuation dropped, spaces as hyphens)."""

import re
import sys
import unittest
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def anchors(path):
    found = set()
    for line in path.read_text().splitlines():
        if line.startswith("#"):
            text = line.lstrip("#").strip().lower()
            found.add(re.sub(r"[^\w\- ]", "", text).replace(" ", "-"))
    return found


class Links(unittest.TestCase):
    def test_every_relative_link_resolves(self):
        pages = [ROOT / "README.md", ROOT / "CHANGELOG.md", *sorted((ROOT / "docs").glob("*.md"))]
        broken = []
        for page in pages:
            for link in re.findall(r"\]\(([^)\s]+)\)", page.read_text()):
                if re.match(r"[a-z]+:", link):
                    continue
                path, _, anchor = link.partition("#")
                target = (page.parent / path).resolve() if path else page
                if not target.exists():
                    broken.append(f"{page.relative_to(ROOT)}: {link} (no such file)")
                elif anchor and target.suffix == ".md" and anchor not in anchors(target):
                    broken.append(f"{page.relative_to(ROOT)}: {link} (no such heading)")
        self.assertEqual(broken, [])

    def test_every_command_in_the_readme_has_its_page(self):
        readme = (ROOT / "README.md").read_text()
        table = readme.split("## Commands", 1)[1].split("\n## ", 1)[0]
        commands = re.findall(r"^\| `([a-z]+)[ `]", table, re.M)
        self.assertGreaterEqual(len(commands), 12)
        for command in commands:
            self.assertTrue((ROOT / "docs" / f"{command}.md").exists(), command)


if __name__ == "__main__":
    sys.exit(unittest.main())
