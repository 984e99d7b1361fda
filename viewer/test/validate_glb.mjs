// Validates a .glb with the Khronos glTF-Validator (npm `gltf-validator`, pinned in
// ../package.json) for tests/replay.rs and prints its report's issue counts and messages as one
// JSON line:  node viewer/test/validate_glb.mjs FILE.glb
import validator from 'gltf-validator';
import { readFileSync } from 'node:fs';

const file = process.argv[2];
const report = await validator.validateBytes(new Uint8Array(readFileSync(file)), {
  uri: file,
  maxIssues: 100,
});
const { numErrors, numWarnings, numInfos, messages } = report.issues;
console.log(JSON.stringify({
  validatorVersion: report.validatorVersion,
  numErrors,
  numWarnings,
  numInfos,
  messages: messages.map((m) => `${['error', 'warning', 'info', 'hint'][m.severity]} ${m.code} ${m.pointer || ''}: ${m.message}`),
  animations: report.info && report.info.animationCount,
  nodes: report.info && report.info.nodeCount,
}));
