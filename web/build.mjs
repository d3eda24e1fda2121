// Builds the WebXR client into hyperguider/xr/static (or --outdir DIR): one IIFE bundle plus the
// page and its style sheet. Deterministic: the same lockfile gives the same bytes, which the
// test suite checks against the shipped copy (tests/test_xr_bundle.py).
import { build } from 'esbuild';
import { copyFileSync, mkdirSync } from 'node:fs';
import { dirname, join, resolve } from 'node:path';
import { fileURLToPath } from 'node:url';

const here = dirname(fileURLToPath(import.meta.url));
const i = process.argv.indexOf('--outdir');
const outdir = i > 0 ? resolve(process.argv[i + 1]) : join(here, '..', 'hyperguider', 'xr', 'static');
mkdirSync(outdir, { recursive: true });
await build({
  entryPoints: [join(here, 'src', 'main.js')],
  outfile: join(outdir, 'hgxr.js'),
  bundle: true,
  format: 'iife',
  minify: true,
  target: ['es2020'],
  legalComments: 'eof',
  sourcemap: false,
  absWorkingDir: here,
  logLevel: 'warning',
});
for (const f of ['index.html', 'style.css']) copyFileSync(join(here, f), join(outdir, f));
console.log(`built ${outdir}`);
