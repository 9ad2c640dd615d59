# placeholder until the benchmark sources land
