// Google Benchmark as bench's runner: each sample is one registered run ("VARIANT/sample",
// its iterations the sample's steps, manual time the steps' own clock, one counter per phase),
// printed as it finishes; --benchmark_out writes them all to one file.
#pragma once

#include <benchmark/benchmark.h>

#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include "mpm/harness/errors.hpp"

namespace bench {

// Console output as Google Benchmark prints it, its context once for the whole run. With
// --benchmark_out=FILE every run also goes to `file` (Google Benchmark's own file output is
// reopened, and so emptied, by each RunSpecifiedBenchmarks call, one per sample).
class Reporter : public benchmark::ConsoleReporter {
 public:
  explicit Reporter(bool color, benchmark::BenchmarkReporter* file = nullptr)
      : benchmark::ConsoleReporter(color ? OO_ColorTabular : OO_Tabular), file_(file) {}
  bool ReportContext(const Context& c) override {
    if (context_printed_) return true;
    context_printed_ = true;
    if (file_) file_->ReportContext(c);
    return ConsoleReporter::ReportContext(c);
  }
  void ReportRuns(const std::vector<Run>& runs) override {
    if (file_) file_->ReportRuns(runs);
    ConsoleReporter::ReportRuns(runs);
  }

 private:
  benchmark::BenchmarkReporter* file_;
  bool context_printed_ = false;
};

// --benchmark_out=FILE and --benchmark_out_format=json|console|csv, written by bench for the
// whole run.
struct FileOutput {
  std::string file;
  std::string format = "json";
  std::ofstream stream;
  std::unique_ptr<benchmark::BenchmarkReporter> reporter;
  void open() {
    if (file.empty()) return;
    if (format == "json")
      reporter = std::make_unique<benchmark::JSONReporter>();
    else if (format == "csv")
      reporter = std::make_unique<benchmark::CSVReporter>();
    else if (format == "console")
      reporter = std::make_unique<benchmark::ConsoleReporter>(benchmark::ConsoleReporter::OO_Tabular);
    else
      throw mpm::UsageError("--benchmark_out_format: unknown format '" + format + "' (json, console or csv)");
    stream.open(file);
    if (!stream) throw mpm::UsageError("--benchmark_out: cannot open '" + file + "' for writing");
    reporter->SetOutputStream(&stream);
    reporter->SetErrorStream(&stream);
  }
};

}  // namespace bench
