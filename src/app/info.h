// `baker info` and `baker formfactors` output.
#pragma once
#include <ostream>

#include "hemicube/hemicube.h"
#include "plan/plan.h"

namespace baker {

// `baker info`: the text report, or with `asJson` the JSON object.
void printInfo(const Scene& scene, bool asJson, std::ostream& out);

// `baker formfactors`: the node matrix (SPEC.md `formfactors`) as a table or JSON.
void printFormFactors(const Scene& scene, const FormFactorSettings& settings,
                      const FormFactorMatrix& m, bool asJson, std::ostream& out);

}  // namespace baker
