# Copyright 2026 tp_promp_ros maintainers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""Every relative link of README.md and doc/*.md reaches a file, and its #anchor a heading."""

from pathlib import Path
import re

import pytest

REPO = Path(__file__).resolve().parents[1]
PAGES = [REPO / 'README.md', *sorted((REPO / 'doc').glob('*.md'))]
LINK = re.compile(r'\]\(([^)\s]+)\)')


def anchor(heading):
    """Return the anchor GitHub gives a Markdown heading's text."""
    text = re.sub(r'[^\w\- ]', '', heading.strip().lower())
    return text.replace(' ', '-')


def anchors(page):
    """Return the anchors of a page's headings (outside code blocks)."""
    text = re.sub(r'```.*?```', '', page.read_text(), flags=re.S)
    return {anchor(h) for h in re.findall(r'^#+ (.+)$', text, re.M)}


def links(page):
    """Return the relative targets (no scheme) a page links to, outside code blocks."""
    text = re.sub(r'```.*?```', '', page.read_text(), flags=re.S)
    return [target for target in LINK.findall(text) if '://' not in target]


def test_the_anchor_rule():
    assert anchor('Cost of a re-estimation') == 'cost-of-a-re-estimation'
    assert anchor("The calibration's share and `fit_auto` alone") == (
        'the-calibrations-share-and-fit_auto-alone')


def test_the_readme_links_the_measurement_pages():
    targets = {t.split('#')[0] for t in links(REPO / 'README.md')}
    assert {'doc/online.md', 'doc/training.md'} <= targets


@pytest.mark.parametrize('page', PAGES, ids=lambda p: p.name)
def test_every_relative_link_resolves(page):
    broken = []
    for target in links(page):
        path, _, fragment = target.partition('#')
        file = (page.parent / path).resolve() if path else page
        if not file.exists():
            broken.append(f'{target}: no file {file}')
        elif fragment and file.suffix == '.md' and fragment not in anchors(file):
            broken.append(f'{target}: no heading #{fragment} in {file.name}')
    assert not broken, broken
