"""Studies over many flights: sweeps and tuning on Ray and Optuna (sweep), the robustness table
(robustness), the article's reproduction (reproduction), and the generated blocks of their docs
(doc_blocks); the commands sweep and tune in cli."""
