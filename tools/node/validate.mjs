// node validate.mjs FILE.glb → the Khronos glTF-Validator report summary as JSON on stdout (exit 1 on errors).
import { readFile } from "node:fs/promises";
import validator from "gltf-validator";

const file = process.argv[2];
if (!file) { console.error("usage: node validate.mjs FILE.glb"); process.exit(2); }
const data = new Uint8Array(await readFile(file));
const report = await validator.validateBytes(data, { uri: file, maxIssues: 200 });
const issues = report.issues;
const out = {
  file, validatorVersion: report.validatorVersion,
  errors: issues.numErrors, warnings: issues.numWarnings, infos: issues.numInfos, hints: issues.numHints,
  messages: issues.messages.filter(m => m.severity <= 1).slice(0, 40)
    .map(m => ({ code: m.code, severity: m.severity, pointer: m.pointer, message: m.message })),
  info: report.info,
};
console.log(JSON.stringify(out));
process.exit(issues.numErrors > 0 ? 1 : 0);
