#!/usr/bin/env node
// Runs the Khronos glTF validator on .gltf/.glb files and prints its report
// (JSON, one per file). Exits 0 when no file has errors, 1 when one has, 2 for
// bad usage or a validator that cannot be loaded.
//
//   node tests/gltf/validate.js [--validator DIR] FILE...
//
// DIR is the installed gltf-validator package (default: the one `npm ci`
// put in BUILD/tests/gltf/node_modules, found through NODE_PATH or next to
// this script). External buffers and images are read relative to each file.
'use strict';
const fs = require('fs');
const path = require('path');

const args = process.argv.slice(2);
let validatorDir = null;
const files = [];
for (let i = 0; i < args.length; ++i) {
  if (args[i] === '--validator') validatorDir = args[++i];
  else files.push(args[i]);
}
if (files.length === 0 || (validatorDir === undefined)) {
  console.error('usage: node validate.js [--validator DIR] FILE...');
  process.exit(2);
}

let validator;
try {
  validator = require(validatorDir ? path.resolve(validatorDir) : 'gltf-validator');
} catch (e) {
  console.error('validate.js: cannot load gltf-validator' + (validatorDir ? ' from ' + validatorDir : '') +
                ': ' + e.message + '; build the gltf_validator target (it runs npm ci)');
  process.exit(2);
}

async function validate(file) {
  const bytes = new Uint8Array(fs.readFileSync(file));
  const dir = path.dirname(path.resolve(file));
  const report = await validator.validateBytes(bytes, {
    uri: path.basename(file),
    maxIssues: 100,
    externalResourceFunction: (uri) =>
      new Promise((resolve, reject) => {
        const target = path.resolve(dir, decodeURIComponent(uri));
        fs.readFile(target, (err, data) => (err ? reject(err.toString()) : resolve(new Uint8Array(data))));
      }),
  });
  console.log(JSON.stringify(report, null, 2));
  const errors = report.issues.numErrors;
  console.error(file + ': ' + errors + ' errors, ' + report.issues.numWarnings + ' warnings, ' +
                report.issues.numInfos + ' infos, ' + report.issues.numHints + ' hints');
  return errors;
}

(async () => {
  let failed = false;
  for (const file of files) {
    try {
      if ((await validate(file)) > 0) failed = true;
    } catch (e) {
      console.error(file + ': the validator failed: ' + e);
      failed = true;
    }
  }
  process.exit(failed ? 1 : 0);
})();
