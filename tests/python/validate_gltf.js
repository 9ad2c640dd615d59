// Validates glTF files with the Khronos glTF validator (npm package gltf-validator):
//   node validate_gltf.js VALIDATOR_DIR FILE...
// prints one JSON line per file {file, errors, warnings, infos, hints, messages} and exits 0.
const fs = require("fs");
const path = require("path");
const validator = require(path.resolve(process.argv[2], "node_modules", "gltf-validator"));

(async () => {
  for (const file of process.argv.slice(3)) {
    const report = await validator.validateBytes(new Uint8Array(fs.readFileSync(file)), {
      uri: path.basename(file),
      maxIssues: 50,
    });
    const issues = report.issues;
    console.log(JSON.stringify({
      file,
      errors: issues.numErrors,
      warnings: issues.numWarnings,
      infos: issues.numInfos,
      hints: issues.numHints,
      messages: issues.messages.map((m) => `${m.severity} ${m.code} ${m.pointer || ""}: ${m.message}`),
    }));
  }
})().catch((e) => {
  console.error(e);
  process.exit(1);
});
